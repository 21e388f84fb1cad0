# A frozen stage-1 policy: base=imitator base.checkpoint=<stage-1 run dir or its policy.pt>
kind: imitator
checkpoint: ???
