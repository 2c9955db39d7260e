import sys
def gen(n, fires=8):
    g=[['.' for _ in range(n)] for _ in range(n)]
    for i in range(n):
        g[0][i]=g[n-1][i]=g[i][0]=g[i][n-1]='#'
    # 2x3 obstacle blocks on a lattice
    for by in range(3, n-4, 6):
        for bx in range(4, n-4, 7):
            for dy in range(3):
                for dx in range(2):
                    g[by+dy][bx+dx]='O'
    g[n//2][0]='B'
    # picture top row first: row index r = y from top
    pic="\n".join("".join(r) for r in g)
    fs=[]
    k=0
    for y in range(2,n-2,max(1,(n-4)//fires)):
        x=(y*7)%(n-4)+2
        # picture row r corresponds to y = n-1-r
        r=n-1-y
        if g[r][x]=='.':
            fs.append((x,y)); 
        if len(fs)==fires: break
    s=f'name = "G{n}"\ndescription = "generated {n}x{n} test map"\nmap = """\n{pic}\n"""\nfires = [\n'
    s+="".join(f'  {{ cell = [{x}, {y}], intensity = "M" }},\n' for x,y in fs)
    s+="]\n"
    open(f"g{n}.toml","w").write(s)
for n in map(int, sys.argv[1:]): gen(n)
