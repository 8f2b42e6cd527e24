"""The program's dependency graph: a small directed graph with the part of networkx's DiGraph
interface the validator uses. Importing networkx costs a fifth of a second, more than
checking a spec; it is imported only to list the cycles of a graph that has one."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any


class _Edges:
    """`graph.edges`: iterate (u, v) pairs; `graph.edges[u, v]` is the edge's attributes."""

    def __init__(self, graph: DiGraph) -> None:
        self._g = graph

    def __iter__(self) -> Iterator[tuple[str, str]]:
        for u, succ in self._g.succ.items():
            for v in succ:
                yield u, v

    def __getitem__(self, uv: tuple[str, str]) -> dict[str, Any]:
        return self._g.succ[uv[0]][uv[1]]

    def __len__(self) -> int:
        return sum(len(s) for s in self._g.succ.values())


class DiGraph:
    """Nodes and edges in insertion order, each with a dict of attributes."""

    def __init__(self) -> None:
        self.node_attrs: dict[str, dict[str, Any]] = {}
        self.succ: dict[str, dict[str, dict[str, Any]]] = {}

    def add_node(self, n: str, **attrs: Any) -> None:
        if n not in self.node_attrs:
            self.node_attrs[n] = {}
            self.succ[n] = {}
        self.node_attrs[n].update(attrs)

    def add_edge(self, u: str, v: str, **attrs: Any) -> None:
        self.add_node(u)
        self.add_node(v)
        self.succ[u].setdefault(v, {}).update(attrs)

    def nodes(self, data: str | None = None) -> Iterator[Any]:
        if data is None:
            yield from self.node_attrs
        else:
            for n, attrs in self.node_attrs.items():
                yield n, attrs.get(data)

    @property
    def edges(self) -> _Edges:
        return _Edges(self)

    def __contains__(self, n: object) -> bool:
        return n in self.node_attrs

    def __len__(self) -> int:
        return len(self.node_attrs)

    def subgraph(self, nodes: Iterable[str]) -> DiGraph:
        """A copy holding these nodes and the edges among them, in this graph's order."""
        keep = set(nodes)
        sub = DiGraph()
        for n, attrs in self.node_attrs.items():
            if n in keep:
                sub.node_attrs[n] = attrs
                sub.succ[n] = {v: a for v, a in self.succ[n].items() if v in keep}
        return sub

    def has_cycle(self) -> bool:
        """Whether any cycle exists (Kahn's algorithm: a graph without one empties)."""
        indegree = dict.fromkeys(self.succ, 0)
        for succ in self.succ.values():
            for v in succ:
                indegree[v] += 1
        todo = [n for n, d in indegree.items() if d == 0]
        seen = 0
        while todo:
            n = todo.pop()
            seen += 1
            for v in self.succ[n]:
                indegree[v] -= 1
                if indegree[v] == 0:
                    todo.append(v)
        return seen < len(self.succ)

    def to_networkx(self) -> Any:
        import networkx as nx

        g = nx.DiGraph()
        for n, attrs in self.node_attrs.items():
            g.add_node(n, **attrs)
        for u, succ in self.succ.items():
            for v, attrs in succ.items():
                g.add_edge(u, v, **attrs)
        return g


def simple_cycles(graph: DiGraph) -> Iterator[list[str]]:
    """Every elementary cycle, as networkx.simple_cycles lists them (networkx is imported
    only when there is a cycle)."""
    if not graph.has_cycle():
        return iter(())
    import networkx as nx

    return nx.simple_cycles(graph.to_networkx())
