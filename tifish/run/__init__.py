"""One sequence through the pipeline: presets (`config`), the Taichi runtime (`runtime`,
`devices`), the flow domain that follows the body (`domain`), the time loop (`loop`;
`free_loop` for a free body), exact solver snapshots (`snapshot`) and `simulate`, which
strings them together for one seq.h5.

Empty on purpose: `import tifish.run` stays light; `tifish.simulate` is the call to use.
"""
