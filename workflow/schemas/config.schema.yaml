$schema: "https://json-schema.org/draft/2020-12/schema"
description: placebench workflow configuration
type: object
additionalProperties: false
required: [benchmarks, data]
properties:
  benchmarks:
    type: array
    minItems: 1
    items: {type: string}
  data:
    type: object
    additionalProperties:
      type: [string, "null"]
  embedded:
    type: object
    additionalProperties: false
    properties:
      seed: {type: integer, minimum: 0, default: 2013}
      duration_s: {type: number, exclusiveMinimum: 0}
    default: {}
  reports: {type: string, default: reports}
  tiles:
    description: >
      Tiles of the quadratic work (placebench.adapters.tiles): the distance matrix of a case is computed in
      blocks of `size` database frames by `size` query frames, each block its own job.
    type: object
    additionalProperties: false
    properties:
      size: {type: integer, minimum: 1, default: 4096}
    default: {}
