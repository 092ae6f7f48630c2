// TODO(issue 2): tests written in this session
