# The hard, repetitive regime: synthcity's grid city (a regular grid of
# straight streets, blocks two lots deep, twelve facade and six roof
# materials) with the training coverage of cvgraph's first version (3000
# extra training poses instead of 16 000). Many places look alike and the
# network has seen few of them: the paper's PPF, which trusts the largest
# cluster of its top-20, fails here while CAPF holds (see the README).
#
#   cvgraph compare -c configs/hard.yaml
synthcity:
  style: grid
  extra_poses: 3000
train:
  epochs: 9  # the preset's networks and tables were made before the default became 12
