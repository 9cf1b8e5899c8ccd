//! Geodesic distances: Dijkstra on the edge graph, the heat method (Crane et al. 2013) and fast marching (Kimmel & Sethian 1998).
