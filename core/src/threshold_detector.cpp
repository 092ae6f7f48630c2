// TODO(issue 2): implemented in this session
