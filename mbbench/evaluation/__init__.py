"""The two campaigns and what they keep.

* the clustering campaign (`mbbench run`, :mod:`.clustering`): methods x datasets x seeds,
  each run by the evaluator (:mod:`.evaluate`) under its limits (:mod:`.limits`);
* the downstream campaign (`mbbench downstream`, :mod:`.downstream`): policies learned from a
  labelling's clusters (:mod:`.clusters`), scored on the tier scale (:mod:`.scores`);
* the results store (:mod:`.results`, rows in :mod:`.rows`), the labels and trained policies
  beside it (:mod:`.labels`, :mod:`.policies`), `mbbench rescore` (:mod:`.rescore`), and the
  opt-in pytest plugin that runs benchmark cases (:mod:`.pytest_plugin`, :mod:`.cases`).
"""
