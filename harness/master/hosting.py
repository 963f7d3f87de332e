"""Which isolated instances share a host process beyond the default (one per FMU binary).

An algebraic loop iterated at every communication point is cheap only when all its members
live in one host, which then iterates it in one message per point
(`harness.master.native.hostloop`); members in several hosts cost a round trip per read of
every iteration. So the isolated members of each iterated loop are placed in one host even
when they are instances of different binaries (the crane demo's controller and crane). A host
then loads several binaries; what a crash costs is unchanged (every instance of the host is
lost, the run ends naming the instance whose call was running: `harness/fmu/isolation`).

Left in their default hosts: loops with an in-process member (the executor iterates those call
by call anyway), members that must be alone (`canBeInstantiatedOnlyOncePerProcess`, or
`host_per_instance = true`), Jacobi coupling and loops that are broken by a delay instead of
iterated (no iteration to batch), and loops whose members are all of one binary (they share
that binary's host already).
"""
from __future__ import annotations

import hashlib

from harness.master.graph import Loop
from harness.master.ports import Unit
from harness.master.system import Options


def loop_host_groups(units: dict[str, Unit], loops: list[Loop], options: Options) -> dict[str, str]:
    """A host group per unit placed with the other members of its loops (units joined by
    several loops share one group); units not named keep their binary's host."""
    from harness.fmu import isolation

    if (options.algebraic_loops != "iterate" or options.coupling == "jacobi"
            or options.host_per_instance):
        return {}
    parent: dict[str, str] = {}

    def root(name: str) -> str:
        while parent[name] != name:
            parent[name] = parent[parent[name]]
            name = parent[name]
        return name

    for loop in loops:
        members = sorted({node.instance for node in loop.nodes})
        if len(members) < 2 or not all(units[m].isolated and not units[m].archive.only_once_per_process
                                       for m in members):
            continue
        for m in members:
            parent.setdefault(m, m)
        for m in members[1:]:
            parent[root(m)] = root(members[0])
    joined: dict[str, list[str]] = {}
    for name in parent:
        joined.setdefault(root(name), []).append(name)
    groups: dict[str, str] = {}
    for names in joined.values():
        binaries = sorted({isolation.binary_group(units[n].archive.binary_path).decode()
                           for n in names})
        if len(binaries) < 2:
            continue
        key = "loop-" + hashlib.sha256("+".join(binaries).encode()).hexdigest()
        groups.update((n, key) for n in names)
    return groups


__all__ = ["loop_host_groups"]
