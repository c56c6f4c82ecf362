"""The markdown pieces both board sections share: one table shape, one mean ± std cell, one mark
for an empty cell, and the order of the task domains (``tasks.DOMAINS``, then anything else)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mbbench.tasks import DOMAINS, TASKS

#: A cell with nothing to show.
EMPTY = "—"
#: The domain of a task the task table does not know (a user's dataset).
OTHER_DOMAIN = "other"


def table(header: Sequence[str], body: Sequence[Sequence[str]]) -> list[str]:
    """A markdown table's lines."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return lines


def mean_std(values: np.ndarray, digits: int = 3) -> str:
    """``mean ± std`` over seeds (population std), the value alone for one seed, or EMPTY."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return EMPTY
    if values.size == 1:
        return f"{values[0]:.{digits}f}"
    return f"{values.mean():.{digits}f} ± {values.std(ddof=0):.{digits}f}"


def domain_of(task: str | None) -> str:
    """The domain the task table gives ``task`` (a task name, or a label such as
    ``"hopper (noisy)"``), or :data:`OTHER_DOMAIN`."""
    known = TASKS.get(str(task).split(" ")[0])
    return known.domain if known is not None else OTHER_DOMAIN


def domains() -> tuple[str, ...]:
    """Every domain in board order: the task table's, then :data:`OTHER_DOMAIN`."""
    return (*DOMAINS, OTHER_DOMAIN)


def domain_rank(domain: str) -> int:
    order = domains()
    return order.index(domain) if domain in order else len(order)
