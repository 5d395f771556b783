# fit tests (issue 5).
