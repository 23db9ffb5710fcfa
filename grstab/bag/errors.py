"""The one exception type of :mod:`grstab.bag` for bad bags and misuse."""


class BagError(ValueError):
    """A bag cannot be written or read as asked: the message is one line, meant for the user.

    A subclass of ValueError, so the ``grstab`` command prints it as ``grstab: <message>`` and exits
    with code 2. I/O failures of the operating system (disk full, permissions) are raised as
    :class:`OSError` carrying the file name instead.
    """
