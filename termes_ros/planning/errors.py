"""The one exception type for bad user input anywhere in the planning core."""


class TermesInputError(ValueError):
    """Bad input from a user or a file: the message is one line, fit to print as it is.

    Command-line tools catch it, print ``termes: error: <message>`` and exit with code 2;
    nodes turn it into a rejected request with the message as the reason.
    """
