"""The exceptions of ddpc_quadruple_tank: each names what was wrong and what is valid."""


class QuadrupleTankError(ValueError):
    """A quadruple-tank parameter is outside its valid range."""
