function v = diff_up (k, expr)
  % Evaluate expr k frames above this function's caller: evalin nested as text (an evalin of a
  % function that itself calls evalin would not climb).
  e = expr;
  for j = 2:k
    e = sprintf ("evalin ('caller', '%s')", strrep (e, "'", "''"));
  end
  v = evalin ("caller", e);
end
