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
    """A DAG whose nodes have ``members`` (labels, in the given order) and ``level`` (0 = top)."""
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
        graph.add_node(names[node], members=members)
    reduced = nx.transitive_reduction(dag)
    graph.add_edges_from((names[u], names[v]) for u, v in reduced.edges())
    for node in reversed(list(nx.topological_sort(graph))):  # parents before children
        parents = list(graph.successors(node))
        graph.nodes[node]["level"] = (
            1 + max(graph.nodes[p]["level"] for p in parents) if parents else 0
        )
    return graph


def layered_positions(graph: nx.DiGraph) -> dict[str, tuple[float, float]]:
    """Parents above children: y = -level, nodes of a level spread evenly on x."""
    levels: dict[int, list[str]] = {}
    for node, data in graph.nodes(data=True):
        levels.setdefault(data["level"], []).append(node)
    positions = {}
    for level, nodes in levels.items():
        nodes.sort(key=lambda n: graph.nodes[n]["members"][0] if graph.nodes[n]["members"] else n)
        for i, node in enumerate(nodes):
            positions[node] = (i - (len(nodes) - 1) / 2, -float(level))
    return positions
