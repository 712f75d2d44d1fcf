"""The errors cmms_drake raises: every one is a ``ValueError`` subclass."""


class CmmsError(ValueError):
    """Bad input to cmms_drake: the message says what is wrong and where."""


class UnreachableError(CmmsError):
    """A pose of the object path cannot be reached by an arm (names s and the arm)."""


class InfeasibleError(CmmsError):
    """No admissible path acceleration exists (names s, sdot and the binding limits).

    Attributes:
        s: the path parameter where the problem is infeasible (None if unknown).
        sdot: the path speed there, 1/s (None if unknown).
    """

    def __init__(self, message, s=None, sdot=None):
        super().__init__(message)
        self.s = s
        self.sdot = sdot
