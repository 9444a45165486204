"""The label hierarchy as a graph (Fig. 8): equivalent labels merged, transitive edges reduced.

Input is the ``hierarchy`` query's edges. Labels joined by 'equivalent' edges
become one node (the connected components of ≡, named "a ≡ b"); 'parent_of'
edges become child -> parent arrows between those nodes, as in Fig. 8;
labels in a cycle of parent_of edges are merged too (they imply each other);
then an arrow implied by a longer path (child -> mid -> parent) is dropped.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import networkx as nx

EQUIV = " ≡ "


def hierarchy_graph(labels: Iterable[str], edges: Iterable[Mapping[str, object]]) -> nx.DiGraph:
    """A DAG whose nodes have ``members`` (labels, in the given order), ``order`` (the
    first member's position) and ``level`` (0 = top)."""
    labels = list(labels)
    order = {label: i for i, label in enumerate(labels)}
    edges = list(edges)
    same = nx.Graph()
    same.add_nodes_from(labels)
    same.add_edges_from((e["a"], e["b"]) for e in edges if e["relation"] == "equivalent")
    group_of = {}
    for component in nx.connected_components(same):
        members = tuple(sorted(component, key=lambda x: order.get(x, len(order))))
        for label in members:
            group_of[label] = members
    arrows = nx.DiGraph()
    arrows.add_nodes_from(set(group_of.values()))
    for e in edges:
        if e["relation"] == "parent_of":
            child, parent = group_of[e["b"]], group_of[e["a"]]
            if child != parent:
                arrows.add_edge(child, parent)
    dag = nx.condensation(arrows)  # merges cycles; node attr 'members' = set of groups
    graph = nx.DiGraph()
    names = {}
    for node, data in dag.nodes(data=True):
        members = sorted(
            (label for group in data["members"] for label in group),
            key=lambda x: order.get(x, len(order)),
        )
        names[node] = EQUIV.join(members)
        graph.add_node(
            names[node], members=members, order=min(order.get(m, len(order)) for m in members)
        )
    reduced = nx.transitive_reduction(dag)
    graph.add_edges_from((names[u], names[v]) for u, v in reduced.edges())
    for node in reversed(list(nx.topological_sort(graph))):  # parents before children
        parents = list(graph.successors(node))
        graph.nodes[node]["level"] = (
            1 + max(graph.nodes[p]["level"] for p in parents) if parents else 0
        )
    return graph


def _mean_x(parents: Iterable[str], positions: Mapping[str, tuple[float, float]]) -> float:
    xs = [positions[p][0] for p in parents if p in positions]
    return sum(xs) / len(xs) if xs else 0.0


def layered_positions(
    graph: nx.DiGraph, char_width: float = 0.12
) -> dict[str, tuple[float, float]]:
    """Parents above children (y = -level); each level left to right, spaced by label width.

    A node is placed under its parents where it can (ordered by the mean x of
    its parents), which keeps arrows short and mostly uncrossed.
    """
    levels: dict[int, list[str]] = {}
    for node, data in sorted(graph.nodes(data=True), key=lambda item: item[1]["order"]):
        levels.setdefault(data["level"], []).append(node)
    positions: dict[str, tuple[float, float]] = {}
    for level in sorted(levels):
        nodes = sorted(
            levels[level], key=lambda node: _mean_x(graph.successors(node), positions)
        )  # stable: ties keep the label order
        xs, x = [], 0.0
        for i, node in enumerate(nodes):
            if i:
                x += char_width * (len(nodes[i - 1]) + len(node)) / 2 + 0.5
            xs.append(x)
        shift = xs[-1] / 2 if xs else 0.0
        for node, x in zip(nodes, xs, strict=True):
            positions[node] = (x - shift, -float(level))
    return positions
