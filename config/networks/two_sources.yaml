# An irrigation-canal-like network: a main line of five pools fed at its head,
# a side branch of three pools fed by a second, weaker source, joined at pool 2,
# draining at the end of the main line. The pumps (0.04 and 0.02 per step) need
# about 33 steps to bring in the 2 units the pools lack. Run it with
#   coal run --scheme coo --cost b --network config/networks/two_sources.yaml --out r.json
nodes: 8
links: [[0, 1], [1, 2], [2, 3], [3, 4], [5, 6], [6, 7], [7, 2]]
sources:
  - {node: 0, max: 0.04}
  - {node: 5, max: 0.02}
sinks:
  - {node: 4, max: null}
positions: [[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [2, 3], [2, 2], [2, 1]]
