# TactiSkill (w/o Safety): no contact-safety term.
defaults: [full]
name: no_safety
terms:
  safety: null
  safety_penalty: null
