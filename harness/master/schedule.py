"""The order in which a communication point is resolved, and where its values live.

The connections and the FMUs' output dependencies form a variable-level graph
(`harness.master.graph`); its schedule is a list of segments, each either plain or one
algebraic loop, each a list of batches: consecutive reads of one FMU's outputs (fmi2GetReal) or
writes of its inputs (fmi2SetReal). Buffer layout, fixed once here:
- `values[0:n_out]`: every output in the graph, in the order read (a get batch reads into a
  contiguous slice);
- `in_vals`: the inputs that are copied from `values` (scaled, or with sources not side by
  side); a set batch whose sources are contiguous and unscaled passes a pointer into `values`.
The derivative pass (`harness.master.derivatives`) uses the same plan on parallel buffers.
"""
from __future__ import annotations

import logging
from typing import NamedTuple

import numpy as np

from harness.master.graph import IN, OUT, Loop, Node, VariableGraph
from harness.master.ports import Link, Port, Unit

log = logging.getLogger("harness.master")


class GetPlan(NamedTuple):
    """Read `ports` of `unit` into values[first:first + len(ports)]."""
    unit: str
    ports: list[Port]
    first: int


class SetPlan(NamedTuple):
    """Set the inputs of `nodes` on `unit` from their connections' sources.

    `links` and `src_idx` (the sources' slots in `values`) are sorted by slot. With `direct`
    the FMU reads values[start:start + n] as is; otherwise in_vals[start:start + n] holds
    ``a * values[src_idx] + b`` (`a`, `b` None when every link is the identity)."""
    unit: str
    nodes: list[Node]
    links: list[Link]
    src_idx: np.ndarray
    direct: bool
    start: int
    a: np.ndarray | None
    b: np.ndarray | None


class Segment(NamedTuple):
    loop: Loop | None
    torn: list[SetPlan]                 # the torn inputs of the loop (set first, always copied)
    body: list[GetPlan | SetPlan]


def batches(nodes: list[Node]) -> list[list[Node]]:
    """`nodes` grouped into runs of the same instance and kind."""
    out: list[list[Node]] = []
    for n in nodes:
        if out and (out[-1][0].instance, out[-1][0].kind) == (n.instance, n.kind):
            out[-1].append(n)
        else:
            out.append([n])
    return out


class Schedule:
    """The resolution plan of one system's connections."""

    def __init__(self, units: dict[str, Unit], links: dict[tuple[str, str], Link],
                 algebraic_loops: str):
        self.notes: list[str] = []
        g = VariableGraph()
        self.node_port: dict[Node, Port] = {}
        for src, tgt, _, _ in links.values():
            s, t = Node(src.component, src.name, OUT), Node(tgt.component, tgt.name, IN)
            self.node_port[s], self.node_port[t] = src, tgt
            g.add_connection(s, t)
        by_unit: dict[str, list[Node]] = {}
        for node in list(g.index):
            by_unit.setdefault(node.instance, []).append(node)
        for name, nodes in by_unit.items():
            unit = units[name]
            every = getattr(unit.archive, "depends_on_every_input", frozenset())
            inputs = {self.node_port[n].var.name: n for n in nodes if n.kind == IN}
            on_every = []
            for n in nodes:
                if n.kind != OUT:
                    continue
                var = self.node_port[n].var.name
                if var in every:
                    on_every.append(n)
                    continue
                for dep in unit.archive.output_dependencies[var]:
                    if dep in inputs:
                        g.add_feedthrough(inputs[dep], n)
            g.add_every_input_feedthrough(list(inputs.values()), on_every)
        self.graph = g
        blocks = g.schedule()
        self.loops = [b.loop for b in blocks if b.loop is not None]
        for loop in self.loops:
            how = (f"iterated at each communication point on {loop.torn_text}"
                   if algebraic_loops == "iterate"
                   else f"broken with a one-step delay on {loop.torn_text}")
            note = f"algebraic loop {loop}: {how}"
            self.notes.append(note)
            log.warning(note)
        outputs = [n for b in blocks for n in b.nodes if n.kind == OUT]
        self.out_index = {n: i for i, n in enumerate(outputs)}
        self.n_out = len(outputs)
        self._links = links
        self.n_in = 0                    # slots of in_vals used
        self.segments: list[Segment] = []
        for b in blocks:
            torn_targets = {t for _, t in b.loop.torn} if b.loop else set()
            torn = [self._set_plan(batch, True)
                    for batch in batches([n for n in b.nodes if n in torn_targets])]
            body = [self._get_plan(batch) if batch[0].kind == OUT else self._set_plan(batch, False)
                    for batch in batches([n for n in b.nodes if n not in torn_targets])]
            self.segments.append(Segment(b.loop, torn, body))

    def link(self, node: Node) -> Link:
        """The connection that drives the input `node`."""
        return self._links[(node.instance, self.node_port[node].var.name)]

    def source_slot(self, link: Link) -> int:
        return self.out_index[Node(link.src.component, link.src.name, OUT)]

    def _get_plan(self, batch: list[Node]) -> GetPlan:
        return GetPlan(batch[0].instance, [self.node_port[n] for n in batch], self.out_index[batch[0]])

    def _set_plan(self, batch: list[Node], force_copy: bool) -> SetPlan:
        links = [self.link(n) for n in batch]
        src_idx = [self.source_slot(lk) for lk in links]
        order = sorted(range(len(batch)), key=lambda i: src_idx[i])
        links = [links[i] for i in order]
        src_idx = [src_idx[i] for i in order]
        identity = all(lk.a == 1.0 and lk.b == 0.0 for lk in links)
        consecutive = all(j == src_idx[0] + k for k, j in enumerate(src_idx))
        src = np.array(src_idx, dtype=np.intp)
        if identity and consecutive and not force_copy:
            return SetPlan(batch[0].instance, batch, links, src, True, src_idx[0], None, None)
        start = self.n_in
        self.n_in += len(batch)
        return SetPlan(batch[0].instance, batch, links, src, False, start,
                       None if identity else np.array([lk.a for lk in links]),
                       None if identity else np.array([lk.b for lk in links]))
