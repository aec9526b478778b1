# binpick profile for the L-bracket in the millimetre bin: the camera and bin (bin_mm.yaml) and
# the bracket's part profile (bracket_part.yaml, written by
# `binpick part --mesh tests/data/bracket.stl --out config/bracket_part.yaml`).
base: bin_mm.yaml
part:
  profile: bracket_part.yaml         # model, symmetry and size-dependent settings
