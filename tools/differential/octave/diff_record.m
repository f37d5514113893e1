function diff_record (kind, v)
  % One draw into DIFF.rec: [episode kind line below n v1 v2 v3]. line is the line of Episode.m
  % the draw came from (0 outside an episode); below names the function Episode called on the
  % way to the draw (0: Episode itself, 1: e_greedy_selection, 2: p_source_selection_FLC, 3: other).
  % The first agent draw after the world's draws of a step takes a snapshot of Episode's
  % workspace (diff_snapshot).
  global DIFF
  st = dbstack (2);  % skip diff_record and the rand/randn/randi stand-in
  names = {st.name};
  k = find (strcmp (names, "Episode"), 1);
  line = 0; below = 0;
  if (! isempty (k))
    line = st(k).line;
    if (k > 1)
      switch (names{k-1})
        case "e_greedy_selection", below = 1;
        case "p_source_selection_FLC", below = 2;
        otherwise, below = 3;
      end
    end
  end
  n = numel (v);
  row = zeros (1, 8);
  row(1:5) = [DIFF.ep + 1, kind, line, below, n];
  row(6:5+min (n, 3)) = v(1:min (n, 3));
  DIFF.nrec += 1;
  if (DIFF.nrec > rows (DIFF.rec))
    DIFF.rec = [DIFF.rec; zeros(rows (DIFF.rec), 8)];
  end
  DIFF.rec(DIFF.nrec, :) = row;
  if (isempty (k))
    return;
  end
  if (below == 0)
    DIFF.world_pending = true;
  elseif (DIFF.world_pending)
    DIFF.world_pending = false;
    diff_snapshot (k - 1, below == 1);  % k-1 frames up from this function's caller's caller
  end
end
