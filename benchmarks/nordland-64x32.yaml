name: nordland-64x32
title: Nordland railway, 64x32 thumbnails, season pairs
description: >
  The Nordland railway filmed by NRK in every season (Suenderhauf, Neubert and Protzel 2013),
  as 64x32 grey thumbnails at 1 fps in the OpenSeqSLAM release format. Recordings are
  time-synchronised: the same frame index is the same place in every season. The seasons that
  are present run, every pairing with the earlier season as database; summer is the database and
  winter the query for the pair that OpenSeqSLAM's reference outputs use.
dataset: nordland-64x32
traversals:
  spring: {images: spring, optional: true}
  summer: {images: summer}
  fall: {images: fall, optional: true}
  winter: {images: winter}
frames: {fps: 1, width: 64, height: 32}
# what the adapters that learn learn from: summer, the database of every pair here (never a query)
training: {name: summer, traversals: [summer]}
# The every-10th-frame subset steps 10 frame indices per position: the paper's +-1 frame is +-1 position.
ground_truth: {kind: frame_sync, tolerance_frames: 10}
protocols:
  seasons:
    kind: season_pairs
    pairs: all
    ranked: true
adapters:
  - seqslam
  - sad
  - hog
  - seq(sad)
  - seq(hog)
  - seqslam-no-contrast
  - seqslam-no-patchnorm
  - seqslam-ds2
  - seqslam-ds5
  - seqslam-ds20
  - seqslam-ds30
  - seqslam-ds40
  # the second paper's methods; the thumbnails are upsampled to their inputs (320x160 grey, 224x112 colour)
  - bow
  - vlad
  - netvlad
  - seq(netvlad)
experiments:
  sequence-length:
    title: Influence of the sequence length ds
    description: SeqSLAM with ds = 2, 5, 10, 20, 30 and 40 frames (Fig. 4 of the paper).
    adapters: [seqslam-ds2, seqslam-ds5, seqslam, seqslam-ds20, seqslam-ds30, seqslam-ds40]
    claim:
      text: >-
        sequence lengths of 20 or 30 seconds already give a very good performance on the Nordland
        dataset, while longer sequences do not show much improvement. Sequence lengths below 10
        seconds lead to a drastic decrease in performance
      source: Sünderhauf, Neubert and Protzel 2013, §B (Fig. 4, spring→winter)
      metric: auc_pr
      expect: ["seqslam > seqslam-ds5", "seqslam-ds5 > seqslam-ds2", "seqslam-ds20 > seqslam"]
  ablation:
    title: Ablation of contrast enhancement and patch normalisation
    description: SeqSLAM as is, without local contrast enhancement, and without patch normalisation.
    adapters: [seqslam, seqslam-no-contrast, seqslam-no-patchnorm]
    claim:
      text: >-
        matching performance significantly drops when either [contrast enhancement or patch
        normalisation] is disabled; patch normalisation has a much larger influence
      source: Sünderhauf, Neubert and Protzel 2013, §C (Fig. 5, measured there on spring→winter)
      metric: recall_at_1
      expect: ["seqslam > seqslam-no-contrast", "seqslam > seqslam-no-patchnorm",
               "seqslam-no-contrast > seqslam-no-patchnorm"]
  sequence-search-under-viewpoint:
    title: A viewpoint-tolerant difference under the sequence search
    description: >
      The paper's proposed future work: does a more tolerant image difference (HOG) under the
      sequence search recover what SAD loses when the view shifts?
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
  # summer alone, and summer followed by winter: the route revisited in another season
  sequences: [[summer], [summer, winter]]
  adapters: [sad, hog]
  exclusion_frames: 60
route_map:
  dataset: nordland-gps
  logs: {spring: spring.csv, summer: summer.csv, fall: fall.csv, winter: winter.csv}
