"""System identification of the actuator and the damper from measured records (docs/identification.md).

By concept:

* :mod:`~hybridsusp_mj.identification.data`: the record CSV (named columns, SI units), read and checked;
* :mod:`~hybridsusp_mj.identification.excitation`: multisine and APRBS signals to run on a rig;
* :mod:`~hybridsusp_mj.identification.actuator_model`: the bench the actuator fit simulates (the rig's
  cylinder kernels), segment by segment;
* :mod:`~hybridsusp_mj.identification.actuator_fit`, :mod:`~hybridsusp_mj.identification.damper_fit`:
  what is fitted, start values, bounds, residuals, held-out validation;
* :mod:`~hybridsusp_mj.identification.fit`: the least-squares fit and the refusal of what the data do
  not determine; :mod:`~hybridsusp_mj.identification.uncertainty`: covariance, identifiability, NRMS,
  whiteness;
* :mod:`~hybridsusp_mj.identification.synthetic`: records with known parameters (tests, benchmark);
* :mod:`~hybridsusp_mj.identification.plots`, :mod:`~hybridsusp_mj.identification.results`: figures
  and files; :mod:`~hybridsusp_mj.identification.command`: ``hybridsusp identify``.
"""
