"""Study analysis (SPEC.md section 7): half-beats, effort and vigour, GLMs, patterns, figures.

Modules, one idea each:
    halfbeats    zero crossings of M(0.5 ℓ, t), chatter merging, exact O(K³) selection
    effort       per-half-beat means, peak moment, effort, vigour, c by total least squares
    models       gamma GLM (log link) and OLS with interaction, through statsmodels
    patterns     normalised M(s/ℓ, phase) per half-beat, mean/sd maps, centre of volume
    periodicity  periodic stretches and phase averages over body-angle half-beats
    figures      the paper's Figs 2 to 5 (matplotlib, Agg)
    report       one offline HTML page
    study        run_analysis(paths, out_dir, **options): the whole study
    synthetic    synth_study(out_dir, ...): results files with planted answers
    validation   the `halfbeats-synthetic` validation case

Nothing here is imported by ``import tifish``.
"""
