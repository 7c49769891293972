"""The exceptions of ddpc_common: each names what was wrong and what is valid."""


class ContractError(ValueError):
    """A message does not follow the contract; ``kind`` names the defect for counting."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


class ParameterError(ValueError):
    """A parameter value is invalid; the message names the parameter, the value and the valid range."""
