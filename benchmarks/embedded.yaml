name: embedded
title: Embedded route in summer, winter and dusk (generated)
description: >
  A railway route in Norway rendered by the project (placebench.embedded.synth, seed from the config) in
  three conditions with strong appearance change: summer light, snow with loss of texture, and dusk
  with a colour cast and sensor noise. Each traversal runs at its own varying speed and stops at a
  station, so frame index is not place; ground truth comes from each traversal's GPS log. See
  datasets/embedded.md.
dataset: embedded
traversals:
  summer: {video: summer.mp4, gps: summer.gps.csv, gps_clock_card: dataset.json}
  winter: {video: winter.mp4, gps: winter.gps.csv, gps_clock_card: dataset.json}
  dusk: {video: dusk.mp4, gps: dusk.gps.csv, gps_clock_card: dataset.json}
  # another world of the generator (seed + 1: other places), 1.5 km in summer; no case uses it
  training: {video: training.mp4, gps: training.gps.csv, gps_clock_card: training.json}
frames: {fps: 1, width: 64, height: 32}
# what the adapters that learn (BoW's vocabulary, VLAD's codebook, NetVLAD's clusters and PCA) learn from
training: {name: elsewhere-summer, traversals: [training], fps: 2}
ground_truth: {kind: position, radius_m: 15, max_gap_s: 3}
protocols:
  seasons:
    kind: season_pairs
    ranked: true
    pairs: [[summer, winter], [summer, dusk], [winter, summer], [winter, dusk], [dusk, summer], [dusk, winter]]
  alternate:
    kind: alternate_split
    traversal: summer
    # Garforth and Webb's split: every source frame (25 fps here), by source frame number; a step
    # of 90 frames (their Bebop step; 3.6 s) makes every offset a whole number of frames
    fps: native
    step_frames: 90
    offsets: ["1/6", "1/3", "1/2", "2/3", "5/6"]
    # the split is judged on the full frames (Table 3); the viewpoint test is the seasons' protocol
    view_sets: [full-frames]
view_sets:
  full-frames: [full]
adapters: [seqslam, sad, hog, seq(sad), seq(hog), bow, vlad, netvlad, seq(netvlad)]
experiments:
  sequence-search-under-viewpoint:
    title: A viewpoint-tolerant difference under the sequence search
    description: >
      Does a more tolerant image difference (HOG) under the sequence search recover what SAD loses
      when the view shifts?
    adapters: [seqslam, sad, hog, seq(sad), seq(hog)]
    claim:
      text: >-
        The core of SeqSLAM, namely the search for matching sequences is in principle unaffected
        by this effect. Thus it is absolutely worthwhile to combine image difference metrics that
        are invariant to reasonable viewpoint changes with the core of SeqSLAM
      source: Sünderhauf, Neubert and Protzel 2013, §D
      metric: recall_at_1
      expect: ["seq(hog)@crop48-s4 > seqslam@crop48-s4", "seq(hog)@crop48-s6 > seqslam@crop48-s6"]
loop_closure:
  sequences: [[summer], [summer, winter]]
  adapters: [sad, hog, netvlad]
  exclusion_frames: 30
