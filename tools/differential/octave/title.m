function varargout = title (varargin)
  % No-op stand-in: the learning code plots as it learns; nothing is drawn here.
  varargout = cell (1, nargout);
end
