// TODO(issue 2)
