"""The exception for bad input."""


class InputError(ValueError):
    """An artist's or caller's mistake, not a failure of the method.

    The message says what is wrong and what to do about it.  A subclass of
    ``ValueError``, so code that catches that keeps working.
    """
