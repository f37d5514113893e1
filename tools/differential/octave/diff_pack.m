function v = diff_pack (varargin)
  v = [];
  for j = 1:numel (varargin)
    v = [v, double(varargin{j}(:)')];
  end
end
