function varargout = rand (varargin)
  % Stand-in for the built-in rand: draws from it and records every value (diff_record).
  [varargout{1:max (nargout, 1)}] = builtin ("rand", varargin{:});
  if (nargin > 0 && ischar (varargin{1}))
    return;  % a state/seed query or setting, not a draw
  end
  global DIFF
  if (DIFF.in_randi)
    DIFF.randi_u = [DIFF.randi_u; varargout{1}(:)];
    return;
  end
  diff_record (1, varargout{1}(:)');
end
