"""Statistical models of the study (SPEC.md §7), all through statsmodels.

- ``gamma_glm``: generalised linear model, gamma family, log link, of a positive response
  against ``log(predictor)`` (default) so that ``response ∝ predictor^exponent``: the paper's
  "exponent of 1.06" of power against effort. ``log_predictor=False`` fits against the
  predictor itself (the exponent is then a rate, 1/unit). Rows with non-positive response or
  predictor (log undefined, gamma support) are dropped and counted.
- ``ols_interaction``: ordinary least squares ``y ~ length + vigour + length:vigour``.
"""
from __future__ import annotations

import warnings

import numpy as np


def gamma_glm(response: np.ndarray, predictor: np.ndarray, log_predictor: bool = True) -> dict:
    """Fit E[response] = exp(b0 + b1 x), x = log(predictor) or predictor; gamma family.

    Returns {"intercept", "exponent", "exponent_se", "exponent_ci" (95 %), "p_value" (Wald, of
    the exponent), "intercept_p_value", "scale", "n", "dropped", "log_predictor"}.
    """
    import statsmodels.api as sm

    y = np.asarray(response, float)
    x = np.asarray(predictor, float)
    keep = np.isfinite(y) & np.isfinite(x) & (y > 0)
    if log_predictor:
        keep &= x > 0
    y, x = y[keep], x[keep]
    out = {"n": int(y.size), "dropped": int((~keep).sum()), "log_predictor": bool(log_predictor)}
    if y.size < 3:
        return out | {"intercept": None, "exponent": None, "exponent_se": None,
                      "exponent_ci": None, "p_value": None, "intercept_p_value": None,
                      "scale": None}
    X = sm.add_constant(np.log(x) if log_predictor else x)
    with warnings.catch_warnings(record=True) as caught:
        # near-exact data (synthetic studies) make statsmodels warn of "perfect prediction":
        # the fit is still right; keep the message in the result instead of on the terminal
        warnings.simplefilter("always")
        fit = sm.GLM(y, X, family=sm.families.Gamma(link=sm.families.links.Log())).fit()
    out["warnings"] = sorted({str(w.message) for w in caught})
    ci = fit.conf_int()
    return out | {"intercept": float(fit.params[0]), "exponent": float(fit.params[1]),
                  "exponent_se": float(fit.bse[1]),
                  "exponent_ci": [float(ci[1, 0]), float(ci[1, 1])],
                  "p_value": float(fit.pvalues[1]), "intercept_p_value": float(fit.pvalues[0]),
                  "scale": float(fit.scale)}


def ols_interaction(y: np.ndarray, length: np.ndarray, vigour: np.ndarray) -> dict:
    """OLS of ``y`` on length (m), vigour (N) and their product, with intercept.

    Returns {"coefficients": {term: value}, "p_values": {term: P}, "r_squared", "n"} with terms
    "Intercept", "length", "vigour", "length:vigour" (SI units).
    """
    import pandas as pd
    import statsmodels.formula.api as smf

    df = pd.DataFrame({"y": np.asarray(y, float), "length": np.asarray(length, float),
                       "vigour": np.asarray(vigour, float)}).dropna()
    if len(df) < 5:
        return {"coefficients": None, "p_values": None, "r_squared": None, "n": int(len(df))}
    fit = smf.ols("y ~ length * vigour", data=df).fit()
    return {"coefficients": {k: float(v) for k, v in fit.params.items()},
            "p_values": {k: float(v) for k, v in fit.pvalues.items()},
            "r_squared": float(fit.rsquared), "n": int(fit.nobs)}
