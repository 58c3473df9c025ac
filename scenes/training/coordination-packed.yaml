version: 1
name: coordination-packed
task: coordination
description: training and validation for coordination; each episode a new case as 'iosg scenes generate coordination' lays out (the target among 5-7 blocks in contact, half the time one resting across its edge)
generator:
  layout: coordination
