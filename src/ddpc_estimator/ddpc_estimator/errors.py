"""The exceptions of ddpc_estimator: each names what was wrong and what is valid."""


class EstimatorParameterError(ValueError):
    """A filter setting is outside its valid range."""


class NetworkShapeError(ValueError):
    """An array does not have the shape the network dimensions require."""
