#include "AggloCriterion.H"
#include "wallPolyPatch.H"
#include "mathematicalConstants.H"

using namespace Foam::constant::mathematical;

template<class CloudType>
void Foam::AggloCriterion<CloudType>::readPatches()
{
    const polyBoundaryMesh& bm = this->owner().mesh().boundaryMesh();
    const dictionary& patches = this->coeffDict().subDict("patches");
    Estar_.setSize(bm.size(), 0);
    gamma_.setSize(bm.size(), 0);
    Phi_.setSize(bm.size(), 0);
    eDry_.setSize(bm.size(), 0);
    mu_.setSize(bm.size(), 0);
    configured_.setSize(bm.size(), false);
    nStick_.setSize(bm.size(), 0);
    nRebound_.setSize(bm.size(), 0);
    massStick_.setSize(bm.size(), 0);
    forAll(bm, patchi)
    {
        const word& name = bm[patchi].name();
        if (!patches.found(name))
        {
            if (isA<wallPolyPatch>(bm[patchi]))
            {
                FatalErrorInFunction
                    << "aggloCriterion: wall patch " << name << " has no entry in patches; "
                    << "run 'agglo openfoam-plugin configure CASE'" << exit(FatalError);
            }
            continue;
        }
        const dictionary& pd = patches.subDict(name);
        Estar_[patchi] = pd.get<scalar>("Estar");
        gamma_[patchi] = pd.get<scalar>("gamma");
        Phi_[patchi] = pd.get<scalar>("Phi");
        eDry_[patchi] = pd.get<scalar>("eDry");
        mu_[patchi] = pd.get<scalar>("mu");
        configured_[patchi] = true;
    }
}


template<class CloudType>
Foam::AggloCriterion<CloudType>::AggloCriterion
(
    const dictionary& dict,
    CloudType& cloud
)
:
    PatchInteractionModel<CloudType>(dict, cloud, typeName),
    kr_(this->coeffDict().template get<scalar>("k_r")),
    kmu_(this->coeffDict().template get<scalar>("k_mu")),
    ka_(this->coeffDict().template get<scalar>("k_a")),
    logImpacts_(this->coeffDict().lookupOrDefault("logImpacts", false))
{
    readPatches();
}


template<class CloudType>
Foam::AggloCriterion<CloudType>::AggloCriterion
(
    const AggloCriterion<CloudType>& pim
)
:
    PatchInteractionModel<CloudType>(pim),
    Estar_(pim.Estar_),
    gamma_(pim.gamma_),
    Phi_(pim.Phi_),
    eDry_(pim.eDry_),
    mu_(pim.mu_),
    configured_(pim.configured_),
    kr_(pim.kr_),
    kmu_(pim.kmu_),
    ka_(pim.ka_),
    logImpacts_(pim.logImpacts_),
    nStick_(pim.nStick_),
    nRebound_(pim.nRebound_),
    massStick_(pim.massStick_)
{}


template<class CloudType>
bool Foam::AggloCriterion<CloudType>::correct
(
    typename CloudType::parcelType& p,
    const polyPatch& pp,
    bool& keepParticle
)
{
    const label patchi = pp.index();
    if (!isA<wallPolyPatch>(pp) || !configured_[patchi])
    {
        return false;
    }

    vector nw, Up;
    this->owner().patchData(p, pp, nw, Up);
    vector& U = p.U();
    const vector Ur = U - Up;
    const scalar vn = Ur & nw;                 // > 0: moving into the wall
    const vector Ut = Ur - vn*nw;
    const scalar vt = mag(Ut);
    keepParticle = true;
    if (vn <= 0)                               // grazing or leaving: no impact
    {
        return true;
    }

    const scalar d = p.d();
    const scalar m = p.mass();
    const scalar R = 0.5*d;
    const scalar FC = 3.0*pi*gamma_[patchi]*R;
    const scalar a0 = cbrt(9.0*pi*gamma_[patchi]*R*R/Estar_[patchi]);
    const scalar dC = a0*a0/(2.0*cbrt(6.0)*R);
    const scalar v0 = Phi_[patchi]*sqrt(FC*dC/m);
    const scalar s = (v0 > 0) ? vn/v0 : GREAT;
    const bool stick = s < 1.0;
    scalar vnOut = 0, vtOut = 0;
    if (stick)
    {
        p.active(false);
        U = Up;
        nStick_[patchi]++;
        massStick_[patchi] += p.nParticle()*m;
    }
    else
    {
        const scalar en = eDry_[patchi]*sqrt(1.0 - 1.0/s);
        scalar et = 1.0;
        if (vt > 0)
        {
            const scalar red =
                kmu_*mu_[patchi]*(1.0 + en)*(1.0 + ka_*v0/vn)*vn/vt;
            et = 1.0 - min(kr_, red);
        }
        U = Up - en*vn*nw + et*Ut;
        p.active(true);
        nRebound_[patchi]++;
        vnOut = en*vn;
        vtOut = et*vt;
    }
    if (logImpacts_)
    {
        Pout<< "aggloImpact " << p.origProc() << " " << p.origId() << " " << pp.name() << " "
            << d << " " << vn << " " << vt << " " << (stick ? "stick" : "rebound") << " "
            << vnOut << " " << vtOut << nl;
    }
    return true;
}


template<class CloudType>
void Foam::AggloCriterion<CloudType>::info(Ostream& os)
{
    PatchInteractionModel<CloudType>::info(os);
    labelList ns(nStick_), nr(nRebound_);
    scalarList ms(massStick_);
    Pstream::listCombineGather(ns, plusEqOp<label>());
    Pstream::listCombineGather(nr, plusEqOp<label>());
    Pstream::listCombineGather(ms, plusEqOp<scalar>());
    const polyBoundaryMesh& bm = this->owner().mesh().boundaryMesh();
    forAll(bm, patchi)
    {
        if (configured_[patchi])
        {
            os  << "    Parcel fate (aggloCriterion): patch " << bm[patchi].name() << nl
                << "      - stick                       = " << ns[patchi] << ", " << ms[patchi] << nl
                << "      - rebound                     = " << nr[patchi] << nl;
        }
    }
}
