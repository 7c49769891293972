"""The exceptions of ddpc_plant: each names what was wrong and what is valid."""


class PlantParameterError(ValueError):
    """A plant parameter is outside its valid range."""
