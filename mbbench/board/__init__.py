"""The published markdown board (`mbbench leaderboard`): the page and its figures
(:mod:`.page`), the ARI tables (:mod:`.ari`), the downstream section (:mod:`.downstream`), and
the markdown cells and tables both sections share (:mod:`.markdown`)."""
