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
    type: object
    additionalProperties: false
    required: [kind]
    properties:
      kind:
        enum: [position, frame_sync, pairs, utm]
        description: >
          position: GPS logs; frame_sync: the same frame index; pairs: a ground-truth file; utm: the
          UTM coordinates in the image names (@UTM_east@UTM_north@zone@letter@...@.jpg)
      file: {type: string, description: "pairs: ground-truth file, relative to the dataset folder"}
      format:
        enum: [csv, corridor-npy, vpr-bench, vpr-tutorial]
        description: >
          pairs: `csv` (query_index,db_index rows), the Corridor dataset's pickled array, VPR-Bench's
          ground_truth_new.npy or the VPR tutorial's GT.npz (GThard the hard set, GTsoft the soft one)
      out_of_range:
        enum: [refuse, clip]
        description: >
          vpr-bench: a reference index outside the database is refused (default) or dropped with a
          counted warning
      radius_m: {type: number, exclusiveMinimum: 0, description: "position, utm (default 25): the hard radius"}
      soft_radius_m:
        type: number
        exclusiveMinimum: 0
        description: >
          position, utm: the soft radius (at least radius_m); a match within it but not within
          radius_m is neither correct nor a false positive (docs/metrics.md, "Soft ground truth")
      max_gap_s: {type: number, exclusiveMinimum: 0, default: 3}
      tolerance_frames: {type: integer, minimum: 0}
      soft_tolerance_frames:
        type: integer
        minimum: 0
        description: frame_sync, the soft tolerance (at least tolerance_frames), as soft_radius_m
  protocols:
    type: object
    minProperties: 1
    propertyNames: {pattern: "^[a-z0-9][a-z0-9-]*$"}
    additionalProperties:
      type: object
      required: [kind]
      oneOf:
        - properties:
            kind: {const: season_pairs}
            pairs:
              oneOf:
                - const: all
                  description: every pairing of the traversals present, the earlier one as database
                - type: array
                  minItems: 1
                  items: {type: array, minItems: 2, maxItems: 2, items: {type: string}}
            ranked: {type: boolean}
          required: [kind, pairs]
          additionalProperties: false
        - properties:
            kind: {const: alternate_split}
            traversal: {type: string}
            fps:
              description: >
                `native`: every source frame, split by source frame number (Garforth and Webb's
                split); a number: frames resampled to that rate by FFmpeg, split by position
              oneOf:
                - {type: number, exclusiveMinimum: 0}
                - {const: native}
            step_s:
              type: number
              exclusiveMinimum: 0
              description: the step in seconds; it must be a whole number of frames at the rate
            step_frames: {type: integer, minimum: 2, description: the step in frames}
            offsets:
              type: array
              minItems: 1
              items: {type: string, pattern: "^[0-9]+/[0-9]+$"}
            tolerance_frames: {type: integer, minimum: 0}
          required: [kind, traversal, fps, offsets]
          oneOf:
            - required: [step_s]
            - required: [step_frames]
          additionalProperties: false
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
  training:
    description: >
      the training data of the adapters that declare a fit stage (a vocabulary, PCA, weights):
      other traversals of the dataset, never a traversal a case queries
    type: object
    additionalProperties: false
    required: [traversals]
    properties:
      name: {type: string, pattern: "^[a-z0-9][a-z0-9+-]*$", description: "the training set's name (default: its traversals joined by '+')"}
      traversals: {type: array, minItems: 1, items: {type: string}}
      fps: {oneOf: [{type: number, exclusiveMinimum: 0}, {const: native}], description: "rate of the training frames (default: the benchmark's)"}
