"""Markdown tables of the results scripts: printed, and written where asked."""


def write_table(lines, markdown: str | None = None) -> str:
    """Joins ``lines``, prints them and writes them (newline-terminated) to ``markdown``."""
    text = "\n".join(lines)
    print(text)
    if markdown:
        with open(markdown, "w") as f:
            f.write(text + "\n")
    return text
