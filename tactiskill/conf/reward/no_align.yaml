# TactiSkill (w/o Align): no human-like alignment term.
defaults: [full]
name: no_align
terms:
  alignment: null
