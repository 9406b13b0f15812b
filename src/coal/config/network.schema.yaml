# JSON Schema of a network file (`coal run --network FILE.yaml`, coal.load_network).
# coal checks the same rules itself, with messages that name the key or the node;
# tests/core/test_networks.py checks that both accept and refuse the same files. What a
# schema cannot say (a node with no flow, a node no source reaches) is checked by
# coal.network.FlowNetwork when the network is built.
$schema: "https://json-schema.org/draft/2020-12/schema"
title: coal network file
type: object
additionalProperties: false
required: [nodes, links, sources]
properties:
  nodes:
    description: "Number of nodes M."
    type: integer
    minimum: 1
  links:
    description: "Undirected links [i, j]; each becomes two flows, i -> j owned by i and j -> i owned by j."
    type: array
    items: {type: array, items: {type: integer, minimum: 0}, minItems: 2, maxItems: 2}
  sources:
    description: "External sources: a pump into `node`, owned by it, bounded by `max` (null: unbounded)."
    type: array
    minItems: 1
    items: &terminal
      type: object
      additionalProperties: false
      required: [node]
      properties:
        node: {type: integer, minimum: 0}
        max: {type: [number, "null"], exclusiveMinimum: 0}
  sinks:
    description: "External sinks: an outflow of `node`, owned by it, bounded by `max`."
    type: array
    items: *terminal
  positions:
    description: "Drawing position [x, y] of every node (optional; default: layers by hop distance)."
    type: array
    items: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
  a:
    description: "Node gains a_i of eq. (15) (optional; default 1, pure integrators)."
    type: array
    items: {type: number}
  input_max:
    description: "Upper bound of every neighbour flow (optional; null: unbounded)."
    type: [number, "null"]
    exclusiveMinimum: 0
  sampling_time:
    description: "Ts (optional; default: the configuration's sampling_time)."
    type: number
    exclusiveMinimum: 0
