function varargout = randn (varargin)
  % Stand-in for the built-in randn: draws from it and records every value (diff_record).
  [varargout{1:max (nargout, 1)}] = builtin ("randn", varargin{:});
  if (nargin > 0 && ischar (varargin{1}))
    return;
  end
  diff_record (2, varargout{1}(:)');
end
