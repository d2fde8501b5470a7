"""One module per section of the results page: ``context(results, where) -> dict | None``
(numbers and computed readings only; ``None``: the section has nothing to show)."""
