"""The learning phase: demonstration samples and their CSV files, the learners, training a
library, scoring it on held-out demonstrations, explaining what it learned, and the scripted
demonstrators that play the trainer."""
