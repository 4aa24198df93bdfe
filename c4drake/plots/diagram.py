"""The closed-loop Diagram's Graphviz text made readable (`c4drake diagram`): the log sinks,
one box per logged signal, are folded into one note naming what is logged."""

from __future__ import annotations

import re

#: A node block of Drake's GetGraphvizString: "sN [shape=none, … label=< … >];".
_NODE = re.compile(r"^(s\d+) \[shape=none.*?^>\];\n", re.S | re.M)
_NAME = re.compile(r"name=([^<\s]+)")


def without_loggers(dot_text: str, sink: str = "VectorLogSink") -> str:
    """`dot_text` without the `sink` nodes and the edges into them; one plain note node in
    their place lists the logged signals ("logged: ee_state, …"), so that the picture shows
    the loop, not its bookkeeping."""
    removed, names = set(), []

    def drop(match):
        block = match.group(0)
        if f"<B>{sink}</B>" not in block:
            return block
        removed.add(match.group(1))
        name = _NAME.search(block)
        names.append(name.group(1).removeprefix("log_") if name else match.group(1))
        return ""

    text = _NODE.sub(drop, dot_text)
    if not removed:
        return dot_text
    edge = re.compile(r"^\S+ -> (s\d+):\S+\n", re.M)
    text = edge.sub(lambda m: "" if m.group(1) in removed else m.group(0), text)
    note = ("logged (VectorLogSink): " + ", ".join(names)).replace('"', "'")
    cut = text.rfind("}\n}")
    line = f'loggers [shape=note, fontsize=10, label="{note}"];\n'
    return text[:cut] + line + text[cut:] if cut >= 0 else text
