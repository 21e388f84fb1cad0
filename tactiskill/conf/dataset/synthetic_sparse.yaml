# The sparse collision model for the retargeting's refinement (hand-placed points on the finger links, a
# pad = its tip site minus a pad depth), the reference that the full model (the default) is measured
# against in benchmarks/reference_contact.py.
defaults: [synthetic]
name: synthetic_sparse
retarget:
  collision_model: sparse
  penetration_iters: 40
