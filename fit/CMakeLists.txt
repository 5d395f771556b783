# fit: tumbler-fit (issue 5). Targets are added as the module is built.
