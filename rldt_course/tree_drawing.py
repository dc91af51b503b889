"""Showing a C4.5 tree: as indented text and drawn as a tree (``C45Tree.to_text`` and ``C45Tree.plot``).

Nothing here changes a tree; ``rldt_course.trees`` is the algorithm, this is how a tree looks.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rldt_course.trees import Leaf, Node, Split

__all__ = ["tree_text", "plot_tree"]


def tree_text(
    root: Node | None,
    feature_names: Sequence[str] | None = None,
    outcome_format: str | Callable[[Hashable], str] | None = None,
    value_names: Mapping[int, Any] | None = None,
) -> str:
    """The tree under ``root`` as indented text, one node per line, the true branch first (see ``C45Tree.to_text``)."""
    if root is None:
        return "(empty tree: add experiences first)"
    lines = []
    stack: list[tuple[Node, int, str]] = [(root, 0, "")]
    while stack:
        node, depth, label = stack.pop()
        indent = "    " * depth
        if isinstance(node, Split):
            test = node.describe(feature_names, value_names)
            lines.append(
                f"{indent}{label}{test}  (gain {node.gain:.3f} bits, n={node.n_experiences})"
            )
            stack.append((node.false_branch, depth + 1, "no: "))
            stack.append((node.true_branch, depth + 1, "yes: "))
        else:
            lines.append(f"{indent}{label}{leaf_text(node, outcome_format, one_line=True)}")
    return "\n".join(lines)


def plot_tree(
    root: Node,
    ax: Any = None,
    feature_names: Sequence[str] | None = None,
    outcome_format: str | Callable[[Hashable], str] | None = None,
    value_names: Mapping[int, Any] | None = None,
):
    """Draw the tree under ``root``: one box per node, edges labelled yes / no (see ``C45Tree.plot``).

    Split boxes show the test, leaf boxes the outcome distribution and the number of
    experiences.  Every node is one text artist with a box; edge labels have no box.
    """
    import matplotlib.pyplot as plt

    positions, n_leaves, depth = _tree_layout(root)
    if ax is None:
        width = min(max(6.0, 1.25 * n_leaves), 60.0)
        height = max(3.0, 1.35 * (depth + 1))
        _, ax = plt.subplots(figsize=(width, height))
    fontsize = 9 if n_leaves <= 40 else 7
    # Levels 1 unit apart, leaves 1 unit apart; edges first, under the boxes.
    for key, (x, y) in positions.items():
        node = key.node
        if isinstance(node, Split):
            for branch, label in ((node.true_branch, "yes"), (node.false_branch, "no")):
                bx, by = positions[_Key(branch)]
                ax.plot([x, bx], [y, by], color="0.45", linewidth=1.0, zorder=1)
                ax.text(
                    x + 0.55 * (bx - x), y + 0.55 * (by - y), label,
                    ha="center", va="center", fontsize=fontsize - 1, color="0.25",
                    backgroundcolor="white", zorder=2,
                )  # fmt: skip
    for key, (x, y) in positions.items():
        node = key.node
        if isinstance(node, Split):
            text = node.describe(feature_names, value_names)
            style = dict(boxstyle="round,pad=0.35", facecolor="#dbe9f6", edgecolor="#4a78a8")
        else:
            text = leaf_text(node, outcome_format, one_line=False)
            pure = len(node.counts) == 1
            style = dict(
                boxstyle="round,pad=0.35",
                facecolor="#e3f1dc" if pure else "#fbf0d0",
                edgecolor="#5c8a4a" if pure else "#b08a2e",
            )
        ax.text(
            x, y, text, ha="center", va="center", fontsize=fontsize,
            bbox=style, zorder=3, linespacing=1.15,
        )  # fmt: skip
    ax.set_xlim(-0.7, n_leaves - 0.3)
    ax.set_ylim(-depth - 0.75, 0.55)
    ax.set_axis_off()
    return ax


# --------------------------------------------------------------------------------------------
# Layout and labels
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Key:
    """Hashable handle on a node by identity (dataclass nodes compare by value)."""

    node: Any

    def __hash__(self) -> int:
        return id(self.node)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Key) and other.node is self.node


def _tree_layout(root: Node) -> tuple[dict[_Key, tuple[float, float]], int, int]:
    """Positions for drawing: leaves 1 apart left to right, a split above the middle of its children."""
    positions: dict[_Key, tuple[float, float]] = {}
    next_leaf = 0
    depth_max = 0
    # Post-order without recursion: (node, depth, children placed?)
    stack: list[tuple[Node, int, bool]] = [(root, 0, False)]
    while stack:
        node, depth, expanded = stack.pop()
        depth_max = max(depth_max, depth)
        if isinstance(node, Leaf):
            positions[_Key(node)] = (float(next_leaf), -float(depth))
            next_leaf += 1
        elif not expanded:
            stack.append((node, depth, True))
            stack.append((node.false_branch, depth + 1, False))
            stack.append((node.true_branch, depth + 1, False))
        else:
            left = positions[_Key(node.true_branch)][0]
            right = positions[_Key(node.false_branch)][0]
            positions[_Key(node)] = ((left + right) / 2, -float(depth))
    return positions, next_leaf, depth_max


def leaf_text(leaf: Leaf, outcome_format: Any, one_line: bool) -> str:
    total = leaf.n_experiences
    if len(leaf.counts) == 1:
        (outcome,) = leaf.counts
        shown = format_outcome(outcome, outcome_format)
        return f"{shown}  (n={total})" if one_line else f"{shown}\nn={total}"
    parts = [
        f"{format_outcome(outcome, outcome_format)}: {count / total:.0%}"
        for outcome, count in leaf.counts.items()
    ]
    if one_line:
        return ", ".join(parts) + f"  (n={total})"
    return "\n".join(parts) + f"\nn={total}"


def format_outcome(outcome: Hashable, outcome_format: Any) -> str:
    if outcome_format is None:
        return format_number(outcome) if isinstance(outcome, float) else str(outcome)
    if callable(outcome_format):
        return str(outcome_format(outcome))
    return outcome_format.format(outcome)


def format_number(value: float) -> str:
    return f"{value:g}"


def feature_name(feature: int, feature_names: Sequence[str] | None) -> str:
    return f"x{feature}" if feature_names is None else str(feature_names[feature])


def value_label(feature: int, value: float, value_names: Mapping[int, Any] | None) -> str:
    labels = None if value_names is None else value_names.get(feature)
    if labels is not None:
        if isinstance(labels, Mapping):
            for key in (value, int(value) if float(value).is_integer() else None):
                if key in labels:
                    return str(labels[key])
        elif float(value).is_integer() and 0 <= int(value) < len(labels):
            return str(labels[int(value)])
    return format_number(value)
