version: 1
name: confusing-packed
task: coordination
description: training and validation for confusing cases; each episode a new case as 'iosg scenes generate confusing' lays out (a packed target plus a same-colour, a same-shape and a textured distractor)
generator:
  layout: confusing
