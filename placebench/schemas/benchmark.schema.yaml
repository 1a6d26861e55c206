$schema: "https://json-schema.org/draft/2020-12/schema"
title: placebench benchmark definition
description: One benchmark = traversals of a dataset, how ground truth is built, protocols and adapters.
type: object
additionalProperties: false
required: [name, title, dataset, traversals, ground_truth, protocols, adapters]
properties:
  name: {type: string, pattern: "^[a-z0-9][a-z0-9-]*$"}
  title: {type: string}
  description: {type: string}
  dataset:
    description: key of config `data` that holds the dataset's local folder
    type: string
  traversals:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[a-z0-9][a-z0-9_]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      oneOf:
        - required: [video]
        - required: [images]
      properties:
        video: {type: string, description: video file, relative to the dataset folder}
        images: {type: string, description: image folder, relative to the dataset folder}
        order:
          enum: [number, name]
          description: >
            images: frame order by the number in each file name (default; a name without a number
            or a number used twice is refused) or, explicitly, by file name (the default of ground
            truth of kind utm)
        gps: {type: string, description: GPS log (NRK format), relative to the dataset folder}
        gps_clock_at_video_start_s:
          type: number
          description: GPS time of day (seconds since midnight) at the video's t = 0
        gps_clock_card:
          type: string
          description: >
            instead of gps_clock_at_video_start_s: a JSON data card, relative to the dataset folder,
            holding traversals.<name>.t0_clock_s (the embedded dataset's dataset.json)
        optional:
          type: boolean
          description: skip this traversal (and its pairs) when its data is absent
  frames:
    type: object
    additionalProperties: false
    properties:
      fps: {type: number, exclusiveMinimum: 0, default: 1}
      width: {type: integer, minimum: 8, default: 64}
      height: {type: integer, minimum: 8, default: 32}
  ground_truth:
    description: >
      how true matches are found; `kind` names a registered ground-truth kind (placebench.truth:
      position: GPS logs; frame_sync: the same frame index; pairs: a ground-truth file; utm: the
      UTM coordinates in the image names; or one added under the `placebench.truth` entry points),
      whose own schema checks the other keys
    type: object
    required: [kind]
    properties:
      kind: {type: string}
  protocols:
    description: >
      `kind` names a registered protocol (placebench.protocols: season_pairs, alternate_split, or
      one added under the `placebench.protocols` entry points), whose own schema checks the other
      keys; every protocol takes `view_sets` (default: every view set) and `ranked`
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[a-z0-9][a-z0-9-]*$"}
    additionalProperties:
      type: object
      required: [kind]
      properties:
        kind: {type: string}
  views:
    description: >
      named views beside the defaults (full, crop48-s0/1/2/4/6, offset40): each side's column
      window in pixels ([left, right), 0-based) or as fractions of the width ({fraction: [a, b]});
      a side without one is uncropped; {offset: f} crops both sides offset by f of the width
    type: object
    propertyNames: {pattern: "^[a-z0-9][a-z0-9.-]*$", not: {const: full}}
    additionalProperties:
      type: object
      additionalProperties: false
      properties:
        offset: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
        db: {$ref: "#/$defs/window"}
        query: {$ref: "#/$defs/window"}
      oneOf:
        - required: [offset]
          not: {anyOf: [{required: [db]}, {required: [query]}]}
        - anyOf: [{required: [db]}, {required: [query]}]
          not: {required: [offset]}
  view_sets:
    description: >
      named lists of views; `viewpoint` (default: crop48-s0, -s1, -s2, -s4, -s6 and offset40) is
      the viewpoint test, which the ranked protocol must run
    type: object
    propertyNames: {pattern: "^[a-z0-9][a-z0-9-]*$"}
    additionalProperties:
      type: array
      minItems: 1
      items: {type: string}
  adapters:
    type: array
    minItems: 1
    items: {type: string}
  experiments:
    description: named groups of adapters compared in their own report section (e.g. an ablation)
    type: object
    propertyNames: {pattern: "^[a-z0-9][a-z0-9-]*$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [title, adapters]
      properties:
        title: {type: string}
        description: {type: string}
        adapters: {type: array, minItems: 1, items: {type: string}}
        claim:
          description: >
            the paper's claim this experiment tests; the report says whether the run supports it,
            contradicts it or cannot tell (paired bootstrap tests of `metric`, Holm-corrected)
          type: object
          additionalProperties: false
          required: [text, source, metric, expect]
          properties:
            text: {type: string, description: the claim, quoted}
            source: {type: string, description: "where it is made, e.g. Sünderhauf et al. 2013, §C"}
            metric: {enum: [auc_pr, recall_at_1, recall_at_5, recall_at_10, recall_at_20, top1_within_2]}
            expect:
              type: array
              minItems: 1
              items:
                type: string
                pattern: "^[^ >]+ > [^ >]+$"
                description: "A > B: A's metric is higher; A and B are adapters, or adapter@view"
  tables:
    description: the report's tables in the layout of Garforth and Webb 2020 (placebench.reporting.paper)
    type: object
    additionalProperties: false
    properties:
      table2:
        description: >
          Table 2: percentage of correct top-1 matches within D = 2 per condition pair of each
          season-pairs protocol, under the viewpoint test's offset view, one column per method (an
          adapter class); a method with several variants here (descriptor sizes) shows, per pair,
          its best variant and names it
        type: object
        additionalProperties: false
        properties:
          methods:
            description: >
              the single-image adapters of the table, each one of the benchmark's adapters; default:
              every single-image (distance) adapter of the benchmark, sequence methods left out
            type: array
            minItems: 1
            items: {type: string}
  statistics:
    description: the bootstrap intervals and paired tests of the report (docs/metrics.md)
    type: object
    additionalProperties: false
    properties:
      block_length: {type: integer, minimum: 1, default: 20, description: consecutive queries per resampled block}
      resamples: {type: integer, minimum: 1, default: 1000}
      seed: {type: integer, minimum: 0, default: 2013}
      level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.95}
      alpha: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.05}
  route_map:
    description: GPS logs drawn on one map in the report (with a table of their defects)
    type: object
    additionalProperties: false
    required: [dataset, logs]
    properties:
      dataset: {type: string, description: key of config `data` holding the logs}
      logs: {type: object, minProperties: 1, additionalProperties: {type: string}}
  loop_closure:
    description: self-similarity of traversals and precision-recall of loop-closure proposals
    type: object
    additionalProperties: false
    required: [sequences, adapters]
    properties:
      sequences:
        description: >
          each a traversal, or traversals driven one after the other (a route revisited in
          another condition); named by joining the traversal names with '+'
        type: array
        minItems: 1
        items: {type: array, minItems: 1, items: {type: string}}
      adapters: {type: array, minItems: 1, items: {type: string}}
      exclusion_frames: {type: integer, minimum: 0, default: 30, description: "frames closer than this in the sequence are never loop closures"}
  examples:
    description: >
      example matches as pictures: for every case of the ranked protocol and each adapter named,
      a few queries (correct and wrong top-1 matches on the full images, chosen from the ground
      truth) each shown beside its matched and its true database frame
    type: object
    additionalProperties: false
    required: [adapters]
    properties:
      adapters: {type: array, minItems: 1, items: {type: string}, description: "adapters of the benchmark's adapters"}
      queries: {type: integer, minimum: 1, maximum: 12, default: 4, description: "queries shown per case and adapter"}
  training:
    description: >
      the training data of the adapters that declare a fit stage (a vocabulary, PCA, weights):
      other traversals of the dataset, never a traversal a case queries; or, with `dataset`,
      traversals of another configured dataset, given with their files in `sources`
    type: object
    additionalProperties: false
    required: [traversals]
    dependentRequired: {dataset: [sources], sources: [dataset]}
    properties:
      name: {type: string, pattern: "^[a-z0-9][a-z0-9+-]*$", description: "the training set's name (default: its traversals joined by '+')"}
      traversals: {type: array, minItems: 1, items: {type: string}}
      dataset: {type: string, description: "another dataset (a key of the config's data) the training traversals come from"}
      sources:
        description: "the training traversals of that dataset: name -> its video or image folder, as traversals are given"
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          properties:
            video: {type: string}
            images: {type: string}
            order: {enum: [number, name]}
          oneOf: [{required: [video]}, {required: [images]}]
      fps: {oneOf: [{type: number, exclusiveMinimum: 0}, {const: native}], description: "rate of the training frames (default: the benchmark's)"}
$defs:
  window:
    oneOf:
      - type: array
        description: "[left, right): columns left .. right - 1, 0-based"
        minItems: 2
        maxItems: 2
        items: {type: integer, minimum: 0}
      - type: object
        additionalProperties: false
        required: [fraction]
        properties:
          fraction:
            description: "[a, b]: columns round(a W) .. round(b W) - 1 of frames W columns wide"
            type: array
            minItems: 2
            maxItems: 2
            items: {type: number, minimum: 0, maximum: 1}
