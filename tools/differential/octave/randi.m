function ri = randi (varargin)
  % Stand-in for randi: Octave's own randi (copied at run time as diff_core_randi, diff_run) (which draws through rand), recorded as one draw:
  % the uniforms it used, then the integer it returned.
  global DIFF
  DIFF.in_randi = true;
  DIFF.randi_u = [];
  ri = diff_core_randi (varargin{:});
  DIFF.in_randi = false;
  u = DIFF.randi_u(:)';
  diff_record (3, [u(1:min (2, numel (u))), ri(:)']);
end
