"""The one exception type users see as a one-line message."""


class AffordlakeError(Exception):
    """Bad input or a failed step, said in one line naming the file/row/field.

    The CLI prints ``affordlake: error: <message>`` and exits with ``exit_code``;
    anything else that escapes is a bug and keeps its traceback.
    """

    exit_code = 2

    def __init__(self, message: str, exit_code: int | None = None) -> None:
        super().__init__(message)
        if exit_code is not None:
            self.exit_code = exit_code
