"""Variable-level ordering on hand-built graphs (no FMUs)."""
from __future__ import annotations

from harness.master.graph import HUB, HUB_NAME, IN, OUT, AlgebraicLoopError, Node, VariableGraph


def out(i, v):
    return Node(i, v, OUT)


def inp(i, v):
    return Node(i, v, IN)


def gridsync_graph(n=2, converter_feedthrough=False):
    """The GridSync contract (DESIGN section 3) for n converters."""
    g = VariableGraph()
    for k in range(1, n + 1):
        for c in ("re", "im"):
            g.add_connection(out(f"vsc{k}", f"i_{c}"), inp("net", f"i_{c}[{k}]"))
            g.add_connection(out("net", f"u_{c}[{k}]"), inp(f"vsc{k}", f"u_{c}"))
    for c in ("re", "im"):
        g.add_connection(out("net", f"i0_{c}"), inp("grid", f"i_{c}"))
        g.add_connection(out("grid", f"u_{c}"), inp("net", f"u0_{c}"))
    for c in ("re", "im"):
        for d in ("re", "im"):
            g.add_feedthrough(inp("grid", f"i_{d}"), out("grid", f"u_{c}"))
            for k in range(1, n + 1):
                g.add_feedthrough(inp("net", f"u0_{d}"), out("net", f"u_{c}[{k}]"))
                g.add_feedthrough(inp("net", f"i_{d}[{k}]"), out("net", f"i0_{c}"))
                for j in range(1, n + 1):
                    g.add_feedthrough(inp("net", f"i_{d}[{k}]"), out("net", f"u_{c}[{j}]"))
                if converter_feedthrough:
                    g.add_feedthrough(inp(f"vsc{k}", f"u_{d}"), out(f"vsc{k}", f"i_{c}"))
    return g


def test_gridsync_chain_order_and_batches():
    blocks = gridsync_graph().schedule()
    assert len(blocks) == 1 and blocks[0].loop is None
    order = blocks[0].nodes
    # one (instance, get/set) run per stage of the chain: converters.i -> network.i0 ->
    # grid.u -> network.u[k] -> converters.u
    runs = []
    for n in order:
        if not runs or runs[-1] != (n.instance, n.kind):
            runs.append((n.instance, n.kind))
    assert runs == [("vsc1", OUT), ("vsc2", OUT), ("net", IN), ("net", OUT), ("grid", IN),
                    ("grid", OUT), ("net", IN), ("net", OUT), ("vsc1", IN), ("vsc2", IN)]
    pos = {str(n) + n.kind: i for i, n in enumerate(order)}
    # every edge goes forwards
    g = gridsync_graph()
    for a, succ in g.succ.items():
        for b in succ:
            assert pos[str(a) + a.kind] < pos[str(b) + b.kind]


def test_loop_is_found_named_and_torn_deterministically():
    g = gridsync_graph(n=1, converter_feedthrough=True)
    loops = g.loops()
    assert len(loops) == 1
    text = str(loops[0])
    assert text.startswith("vsc1.i_re -> net.i_re[1] -> net.i0_re -> grid.i_re -> grid.u_re")
    assert text.endswith("-> vsc1.u_re -> vsc1.i_re")
    # the same graph gives the same cut every time; every cut edge is a connection
    assert [str(s) + "->" + str(t) for s, t in loops[0].torn] == \
        [str(s) + "->" + str(t) for s, t in gridsync_graph(1, True).loops()[0].torn]
    assert all(e in g.connection_edges for e in loops[0].torn)
    # with the cut edges removed the loop's nodes are in dependency order
    torn = set(loops[0].torn)
    pos = {n: i for i, n in enumerate(loops[0].nodes)}
    for a in loops[0].nodes:
        for b in g.succ[a]:
            if b in pos and (a, b) not in torn:
                assert pos[a] < pos[b]


def test_algebraic_loop_error_names_the_variables():
    g = VariableGraph()
    g.add_connection(out("a", "y"), inp("b", "u"))
    g.add_connection(out("b", "y"), inp("a", "u"))
    g.add_feedthrough(inp("a", "u"), out("a", "y"))
    g.add_feedthrough(inp("b", "u"), out("b", "y"))
    err = AlgebraicLoopError(g.loops())
    assert str(err) == "algebraic loop: a.y -> b.u -> b.y -> a.u -> a.y"


def test_no_feedthrough_means_no_loop():
    g = VariableGraph()
    g.add_connection(out("a", "y"), inp("b", "u"))
    g.add_connection(out("b", "y"), inp("a", "u"))
    g.add_feedthrough(inp("a", "u"), out("a", "y"))      # only a is direct feedthrough
    assert g.loops() == []
    order = [str(n) for b in g.schedule() for n in b.nodes]
    assert order == ["b.y", "a.u", "a.y", "b.u"]


def hub_graph(n):
    """`gridsync_graph(n)` with the network's u[k] declared on every input (FMI 2.0 default):
    through the network's hub instead of an edge from each input to each u[k]."""
    g = VariableGraph()
    for k in range(1, n + 1):
        for c in ("re", "im"):
            g.add_connection(out(f"vsc{k}", f"i_{c}"), inp("net", f"i_{c}[{k}]"))
            g.add_connection(out("net", f"u_{c}[{k}]"), inp(f"vsc{k}", f"u_{c}"))
    for c in ("re", "im"):
        g.add_connection(out("net", f"i0_{c}"), inp("grid", f"i_{c}"))
        g.add_connection(out("grid", f"u_{c}"), inp("net", f"u0_{c}"))
    for c in ("re", "im"):
        for d in ("re", "im"):
            g.add_feedthrough(inp("grid", f"i_{d}"), out("grid", f"u_{c}"))
            for k in range(1, n + 1):
                g.add_feedthrough(inp("net", f"i_{d}[{k}]"), out("net", f"i0_{c}"))
    net_inputs = [n_ for n_ in g.index if n_.instance == "net" and n_.kind == IN]
    g.add_every_input_feedthrough(net_inputs, [out("net", f"u_{c}[{k}]") for k in range(1, n + 1)
                                               for c in ("re", "im")])
    return g


def test_every_input_hub_gives_the_order_of_all_the_edges():
    for n in (1, 2, 7):
        explicit = [(b.loop is None, [str(x) + x.kind for x in b.nodes])
                    for b in gridsync_graph(n).schedule()]
        hub = [(b.loop is None, [str(x) + x.kind for x in b.nodes]) for b in hub_graph(n).schedule()]
        assert hub == explicit
        assert not any(HUB_NAME in name for _, nodes in hub for name in nodes)


def test_every_input_hub_keeps_the_graph_linear():
    # nodes: 4 per converter at the converter, 4 per converter at the network, 8 at the
    # grid and GCP, 1 hub; edges: 4n + 4 connections, 4n into i0 (as gridsync_graph writes
    # them), 4 in the grid, 2n + 2 into the hub and 2n out of it: 12n + 10, where an edge per
    # input and u[k] would add 2n (2n + 2)
    for n in (10, 100, 1000):
        g = hub_graph(n)
        assert len(g.index) == 8 * n + 9
        assert len(g.edges) == 12 * n + 10
    blocks = hub_graph(1000).schedule()
    assert len(blocks) == 1 and len(blocks[0].nodes) == 8 * 1000 + 8


def test_a_loop_through_a_hub_is_reported_without_it():
    g = VariableGraph()
    g.add_connection(out("a", "y"), inp("b", "u"))
    g.add_connection(out("b", "y"), inp("a", "u"))
    g.add_feedthrough(inp("a", "u"), out("a", "y"))
    g.add_every_input_feedthrough([inp("b", "u")], [out("b", "y")])
    (loop,) = g.loops()
    assert str(loop) == "a.y -> b.u -> b.y -> a.u -> a.y"
    assert all(n.kind != HUB for n in loop.nodes)
