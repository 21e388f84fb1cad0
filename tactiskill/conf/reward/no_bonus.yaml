# TactiSkill (w/o Bonus): no tactile guidance term.
defaults: [full]
name: no_bonus
terms:
  guidance: null
