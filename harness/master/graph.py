"""Variable-level evaluation order for one communication point.

Nodes are (instance, variable) pairs: outputs (read with fmi2Get*) and inputs (written with
fmi2Set*). Edges: a connection source -> target, and inside an FMU input -> output where
`ModelStructure/Outputs` says the output depends directly on that input. A topological order
of this graph resolves a communication point without delay; a cycle is an algebraic loop.

Outputs that depend on every input of their FMU (FMI 2.0: no `dependencies` attribute) are
joined through one hub node per FMU, input -> hub -> output: 2N edges instead of N x N for a
network of N converters. A hub is ordered as soon as it is ready and is not part of the
schedule's blocks, so the order is the one the N x N edges would give.

Everything here is O((V + E) log V): ready nodes wait in heaps, edges are deduplicated by set.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import NamedTuple

from harness.errors import UserError

OUT, IN, HUB = "out", "in", "hub"
#: the variable name of a hub node (not a valid FMI variable name: no clash)
HUB_NAME = "(every input)"


class Node(NamedTuple):
    """A variable of an instance (a NamedTuple: hashed in C, the graph hashes nodes a lot)."""
    instance: str
    variable: str
    kind: str                                  # OUT, IN or HUB

    def __str__(self) -> str:
        return f"{self.instance}.{self.variable}"


@dataclass
class Loop:
    """An algebraic loop (a strongly connected set of variables)."""
    nodes: list[Node]                          # every variable in the loop, in evaluation order
    cycle: list[Node]                          # one cycle through it, first node repeated at the end
    torn: list[tuple[Node, Node]]              # connections cut so the rest is evaluated in order

    def __str__(self) -> str:
        return " -> ".join(str(n) for n in self.cycle)

    @property
    def torn_text(self) -> str:
        return ", ".join(f"{s} -> {t}" for s, t in self.torn)


@dataclass
class Block:
    """A run of nodes evaluated in order; with `loop` set, a loop to iterate or to break."""
    nodes: list[Node]
    loop: Loop | None = None


class AlgebraicLoopError(UserError):
    def __init__(self, loops: list[Loop]):
        self.loops = loops
        text = "; ".join(str(loop) for loop in loops)
        super().__init__(f"algebraic loop{'s' if len(loops) > 1 else ''}: {text}")


@dataclass
class VariableGraph:
    index: dict[Node, int] = field(default_factory=dict)       # insertion order: the tie-break
    succ: dict[Node, list[Node]] = field(default_factory=dict)
    pred: dict[Node, list[Node]] = field(default_factory=dict)
    connection_edges: set[tuple[Node, Node]] = field(default_factory=set)
    edges: set[tuple[Node, Node]] = field(default_factory=set)

    def add_node(self, node: Node) -> Node:
        if node not in self.index:
            self.index[node] = len(self.index)
            self.succ[node], self.pred[node] = [], []
        return node

    def _edge(self, a: Node, b: Node) -> None:
        self.add_node(a), self.add_node(b)
        if (a, b) not in self.edges:
            self.edges.add((a, b))
            self.succ[a].append(b)
            self.pred[b].append(a)

    def add_connection(self, source: Node, target: Node) -> None:
        self._edge(source, target)
        self.connection_edges.add((source, target))

    def add_feedthrough(self, input_node: Node, output_node: Node) -> None:
        self._edge(input_node, output_node)

    def add_every_input_feedthrough(self, inputs: list[Node], outputs: list[Node]) -> None:
        """`outputs` depend on every one of `inputs` (all of one instance): through its hub."""
        if not inputs or not outputs:
            return
        hub = self.add_node(Node(outputs[0].instance, HUB_NAME, HUB))
        for i in inputs:
            self._edge(i, hub)
        for o in outputs:
            self._edge(hub, o)

    # --- strongly connected components (Tarjan, iterative, deterministic) -------------------
    def components(self) -> list[list[Node]]:
        order: dict[Node, int] = {}
        low: dict[Node, int] = {}
        on_stack: set[Node] = set()
        stack: list[Node] = []
        result: list[list[Node]] = []
        for root in self.index:
            if root in order:
                continue
            work = [(root, iter(self.succ[root]))]
            order[root] = low[root] = len(order)
            stack.append(root), on_stack.add(root)
            while work:
                node, it = work[-1]
                advanced = False
                for nxt in it:
                    if nxt not in order:
                        order[nxt] = low[nxt] = len(order)
                        stack.append(nxt), on_stack.add(nxt)
                        work.append((nxt, iter(self.succ[nxt])))
                        advanced = True
                        break
                    if nxt in on_stack:
                        low[node] = min(low[node], order[nxt])
                if advanced:
                    continue
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == order[node]:
                    comp = []
                    while True:
                        n = stack.pop()
                        on_stack.discard(n)
                        comp.append(n)
                        if n == node:
                            break
                    result.append(sorted(comp, key=self.index.__getitem__))
        return result

    def loops(self) -> list[Loop]:
        return [b.loop for b in self.schedule() if b.loop is not None]

    # --- ordering -------------------------------------------------------------------------------
    def _order(self, nodes: list[Node], succ, pred) -> list[Node]:
        """Kahn's algorithm; among ready nodes prefer the same (instance, kind) as the last one,
        then outputs before inputs, then insertion order: this batches get/set calls per FMU.
        Hubs go first whenever ready and do not count as the last node."""
        members = set(nodes)
        index = self.index
        indeg = {n: sum(1 for p in pred(n) if p in members) for n in nodes}
        groups: dict[tuple[str, str], list[tuple[int, Node]]] = {}
        by_kind: dict[str, list[tuple[int, Node]]] = {OUT: [], IN: [], HUB: []}
        done: set[Node] = set()

        def ready(n: Node) -> None:
            item = (index[n], n)
            heapq.heappush(by_kind[n.kind], item)
            if n.kind != HUB:
                heapq.heappush(groups.setdefault((n.instance, n.kind), []), item)

        def pop(heap) -> Node | None:
            while heap:
                _, n = heapq.heappop(heap)
                if n not in done:
                    return n
            return None

        for n in nodes:
            if indeg[n] == 0:
                ready(n)
        out: list[Node] = []
        last = None
        while True:
            best = pop(by_kind[HUB])
            if best is None and last is not None:
                best = pop(groups.get(last, []))
            if best is None:
                best = pop(by_kind[OUT])
            if best is None:
                best = pop(by_kind[IN])
            if best is None:
                break
            done.add(best)
            out.append(best)
            if best.kind != HUB:
                last = (best.instance, best.kind)
            for s in succ(best):
                if s in members:
                    indeg[s] -= 1
                    if indeg[s] == 0:
                        ready(s)
        return out

    def _find_cycle(self, nodes: list[Node], torn: set[tuple[Node, Node]]) -> list[Node] | None:
        members = set(nodes)
        color: dict[Node, int] = {}
        for root in nodes:
            if root in color:
                continue
            path = [root]
            color[root] = 1
            iters = [iter(self.succ[root])]
            while iters:
                for nxt in iters[-1]:
                    if nxt not in members or (path[-1], nxt) in torn:
                        continue
                    if color.get(nxt) == 1:
                        return path[path.index(nxt):] + [nxt]
                    if nxt not in color:
                        color[nxt] = 1
                        path.append(nxt)
                        iters.append(iter(self.succ[nxt]))
                        break
                else:
                    color[path.pop()] = 2
                    iters.pop()
        return None

    def _loop(self, nodes: list[Node]) -> Loop:
        torn: set[tuple[Node, Node]] = set()
        first_cycle = None
        while (cycle := self._find_cycle(nodes, torn)) is not None:
            if first_cycle is None:
                first_cycle = cycle
            edges = [(a, b) for a, b in zip(cycle, cycle[1:]) if (a, b) in self.connection_edges]
            torn.add(min(edges, key=lambda e: (self.index[e[1]], self.index[e[0]])))
        # rotate the reported cycle to start at its first-declared variable; hubs stay hidden
        body = [n for n in first_cycle[:-1] if n.kind != HUB]
        start = min(range(len(body)), key=lambda i: self.index[body[i]])
        cycle = body[start:] + body[:start] + [body[start]]
        ordered = self._order(nodes, lambda n: [s for s in self.succ[n] if (n, s) not in torn],
                              lambda n: [p for p in self.pred[n] if (p, n) not in torn])
        torn_list = sorted(torn, key=lambda e: (self.index[e[1]], self.index[e[0]]))
        return Loop([n for n in ordered if n.kind != HUB], cycle, torn_list)

    def schedule(self) -> list[Block]:
        """Blocks in evaluation order: plain runs of nodes and loops."""
        comps = self.components()
        comp_of = {n: i for i, c in enumerate(comps) for n in c}
        looped = [len(c) > 1 or c[0] in self.succ[c[0]] for c in comps]
        # condensation: one representative node per component for the ordering heuristic
        rep = [c[0] for c in comps]
        csucc = [sorted({comp_of[s] for n in c for s in self.succ[n]} - {i}) for i, c in enumerate(comps)]
        cpred = [sorted({comp_of[p] for n in c for p in self.pred[n]} - {i}) for i, c in enumerate(comps)]
        rep_index = {rep[i]: i for i in range(len(comps))}
        order = self._order(rep, lambda n: [rep[j] for j in csucc[rep_index[n]]],
                            lambda n: [rep[j] for j in cpred[rep_index[n]]])
        blocks: list[Block] = []
        for r in order:
            i = rep_index[r]
            if looped[i]:
                loop = self._loop(comps[i])
                blocks.append(Block(loop.nodes, loop))
            elif r.kind == HUB:
                continue
            elif blocks and blocks[-1].loop is None:
                blocks[-1].nodes.append(r)
            else:
                blocks.append(Block([r]))
        return blocks
