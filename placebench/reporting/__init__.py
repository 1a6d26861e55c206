"""The report: leaderboard and figures, results bundles, the leaderboard site, route maps, pair matrices, costs."""
