name: corridor
title: Corridor, reference against query
description: >
  An indoor corridor traversed twice (Milford 2013): 111 reference and 111 query images, 160x120
  RGB, converted to grey and resized to 64x32 as the frames rule does. Ground truth is the
  dataset's own list of correct reference images per query, converted once from its pickled array.
dataset: corridor
traversals:
  ref: {images: ref}
  query: {images: query}
# what the adapters that learn learn from: the reference traversal (the database, never a query)
training: {name: ref, traversals: [ref]}
ground_truth: {kind: pairs, file: ground_truth_new.npy, format: corridor-npy}
protocols:
  ref-query:
    kind: season_pairs
    pairs: [[ref, query]]
    ranked: true
adapters: [seqslam, sad, hog, seq(sad), seq(hog), bow, bow-k10000, vlad, vlad-k16, netvlad, seq(netvlad)]
