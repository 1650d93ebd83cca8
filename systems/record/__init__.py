"""The recording system: the Rerun recorder, what it draws, its kernels and the one definition of
a recording's layout (:mod:`motes.systems.record.layout`), which the reader imports too."""
