"""The exceptions of ddpc_controller: each names what was wrong and what is valid."""


class ControllerParameterError(ValueError):
    """A controller setting is outside its valid range."""


class QpError(RuntimeError):
    """The QP could not be solved to the required accuracy."""
